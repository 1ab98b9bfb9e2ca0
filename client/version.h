// The version of mend this library was built from.
#ifndef MEND_CLIENT_VERSION_H_
#define MEND_CLIENT_VERSION_H_

namespace mend::client {
const char* Version();
}  // namespace mend::client

#endif  // MEND_CLIENT_VERSION_H_
