#include "client/version.h"

namespace mend::client {
const char* Version() { return "0.1.0"; }
}  // namespace mend::client
