#include "client/qtm_labels.h"

#include <algorithm>
#include <map>
#include <optional>

#include "client/format_util.h"

namespace mend::client {
namespace {

// One element of the document; the tree is a flat vector, node 0 the root.
struct XmlNode {
  std::string name;
  std::vector<std::pair<std::string, std::string>> attributes;
  std::string text;  // character data directly inside, entities decoded
  std::vector<int> children;
  size_t offset = 0;  // of the '<' that opened it

  const std::string* Attribute(std::string_view key) const {
    for (const auto& [k, v] : attributes) {
      if (k == key) return &v;
    }
    return nullptr;
  }
};

size_t LineAt(std::string_view text, size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + size_t(std::count(text.begin(), text.begin() + long(offset), '\n'));
}

bool IsNameChar(char c) {
  return !(c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '/' || c == '>' || c == '=' ||
           c == '<' || c == '"' || c == '\'' || c == '&');
}
bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

void AppendUtf8(uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

class XmlParser {
 public:
  XmlParser(std::string_view text, std::string who) : text_(text), who_(std::move(who)) {}

  Result<std::vector<XmlNode>> Parse() {
    size_t pos = 0;
    const size_t n = text_.size();
    while (pos < n) {
      if (text_[pos] != '<') {
        size_t end = text_.find('<', pos);
        if (end == std::string_view::npos) end = n;
        if (Status s = Text(pos, text_.substr(pos, end - pos)); !s.ok()) return s;
        pos = end;
        continue;
      }
      const std::string_view rest = text_.substr(pos);
      if (rest.starts_with("<!--")) {
        const size_t end = text_.find("-->", pos + 4);
        if (end == std::string_view::npos) return Error(pos, "comment is never closed");
        pos = end + 3;
      } else if (rest.starts_with("<![CDATA[")) {
        const size_t end = text_.find("]]>", pos + 9);
        if (end == std::string_view::npos) return Error(pos, "CDATA section is never closed");
        if (open_.empty()) return Error(pos, "CDATA outside the root element");
        nodes_[size_t(open_.back())].text += text_.substr(pos + 9, end - pos - 9);
        pos = end + 3;
      } else if (rest.starts_with("<?")) {
        const size_t end = text_.find("?>", pos + 2);
        if (end == std::string_view::npos) return Error(pos, "<? declaration is never closed");
        pos = end + 2;
      } else if (rest.starts_with("<!")) {
        // <!DOCTYPE ...> possibly with an internal subset in [ ].
        size_t end = pos + 2;
        int brackets = 0;
        while (end < n && !(text_[end] == '>' && brackets == 0)) {
          if (text_[end] == '[') ++brackets;
          if (text_[end] == ']') --brackets;
          ++end;
        }
        if (end >= n) return Error(pos, "<! declaration is never closed");
        pos = end + 1;
      } else if (rest.starts_with("</")) {
        size_t p = pos + 2;
        const size_t name_start = p;
        while (p < n && IsNameChar(text_[p])) ++p;
        const std::string_view name = text_.substr(name_start, p - name_start);
        while (p < n && IsSpace(text_[p])) ++p;
        if (p >= n || text_[p] != '>') return Error(pos, "end tag </" + std::string(name) + " is not closed by '>'");
        if (open_.empty()) return Error(pos, "end tag </" + std::string(name) + "> without a start tag");
        const XmlNode& top = nodes_[size_t(open_.back())];
        if (top.name != name) {
          return Error(pos, "end tag </" + std::string(name) + "> does not match <" + top.name +
                                "> opened at line " + std::to_string(LineAt(text_, top.offset)));
        }
        open_.pop_back();
        pos = p + 1;
      } else {
        auto next = StartTag(pos);
        if (!next.ok()) return next.status();
        pos = *next;
      }
    }
    if (!open_.empty()) {
      const XmlNode& top = nodes_[size_t(open_.back())];
      return Error(n, "<" + top.name + "> opened at line " +
                          std::to_string(LineAt(text_, top.offset)) + " is never closed");
    }
    if (nodes_.empty()) return Error(n, "no root element");
    return std::move(nodes_);
  }

 private:
  Status Error(size_t offset, const std::string& what) const {
    return Status::Corrupt(who_ + ":" + std::to_string(LineAt(text_, offset)) +
                           ": malformed XML: " + what);
  }

  Status Decode(size_t offset, std::string_view raw, std::string* out) const {
    for (size_t i = 0; i < raw.size(); ++i) {
      if (raw[i] != '&') {
        out->push_back(raw[i]);
        continue;
      }
      const size_t semi = raw.find(';', i);
      if (semi == std::string_view::npos || semi - i > 12) {
        return Error(offset + i, "'&' does not start an entity");
      }
      const std::string_view entity = raw.substr(i + 1, semi - i - 1);
      if (entity == "amp") {
        out->push_back('&');
      } else if (entity == "lt") {
        out->push_back('<');
      } else if (entity == "gt") {
        out->push_back('>');
      } else if (entity == "quot") {
        out->push_back('"');
      } else if (entity == "apos") {
        out->push_back('\'');
      } else if (entity.size() >= 2 && entity[0] == '#') {
        const bool hex = entity[1] == 'x' || entity[1] == 'X';
        const std::string_view digits = entity.substr(hex ? 2 : 1);
        uint32_t cp = 0;
        bool ok = !digits.empty();
        for (char c : digits) {
          int d = -1;
          if (c >= '0' && c <= '9') d = c - '0';
          if (hex && c >= 'a' && c <= 'f') d = c - 'a' + 10;
          if (hex && c >= 'A' && c <= 'F') d = c - 'A' + 10;
          if (d < 0) ok = false;
          if (!ok) break;
          cp = cp * (hex ? 16 : 10) + uint32_t(d);
          if (cp > 0x10FFFF) ok = false;
        }
        if (!ok || cp == 0) return Error(offset + i, "bad character reference &" + std::string(entity) + ";");
        AppendUtf8(cp, out);
      } else {
        return Error(offset + i, "unknown entity &" + std::string(entity) + ";");
      }
      i = semi;
    }
    return Status::Ok();
  }

  Status Text(size_t offset, std::string_view raw) {
    if (open_.empty()) {
      if (!TrimWhitespace(raw).empty()) return Error(offset, "text outside the root element");
      return Status::Ok();
    }
    return Decode(offset, raw, &nodes_[size_t(open_.back())].text);
  }

  // Parses the start tag at `pos`; returns the position after it.
  Result<size_t> StartTag(size_t pos) {
    const size_t n = text_.size();
    size_t p = pos + 1;
    const size_t name_start = p;
    while (p < n && IsNameChar(text_[p])) ++p;
    if (p == name_start) return Error(pos, "'<' is not followed by an element name");
    if (open_.empty() && !nodes_.empty()) {
      return Error(pos, "a second root element <" +
                            std::string(text_.substr(name_start, p - name_start)) + ">");
    }
    XmlNode node;
    node.name = std::string(text_.substr(name_start, p - name_start));
    node.offset = pos;
    bool self_closing = false;
    for (;;) {
      while (p < n && IsSpace(text_[p])) ++p;
      if (p >= n) return Error(pos, "<" + node.name + " is never closed by '>'");
      if (text_[p] == '>') {
        ++p;
        break;
      }
      if (text_[p] == '/') {
        if (p + 1 >= n || text_[p + 1] != '>') return Error(p, "'/' inside <" + node.name + ">");
        self_closing = true;
        p += 2;
        break;
      }
      const size_t key_start = p;
      while (p < n && IsNameChar(text_[p])) ++p;
      if (p == key_start) return Error(p, "unexpected character in <" + node.name + ">");
      std::string key(text_.substr(key_start, p - key_start));
      while (p < n && IsSpace(text_[p])) ++p;
      if (p >= n || text_[p] != '=') return Error(p, "attribute " + key + " has no '=' value");
      ++p;
      while (p < n && IsSpace(text_[p])) ++p;
      if (p >= n || (text_[p] != '"' && text_[p] != '\'')) {
        return Error(p, "attribute " + key + " value is not quoted");
      }
      const char quote = text_[p];
      const size_t value_start = p + 1;
      const size_t value_end = text_.find(quote, value_start);
      if (value_end == std::string_view::npos) return Error(p, "attribute " + key + " value is never closed");
      const std::string_view raw = text_.substr(value_start, value_end - value_start);
      if (raw.find('<') != std::string_view::npos) return Error(p, "'<' inside attribute " + key);
      if (node.Attribute(key)) return Error(p, "attribute " + key + " given twice");
      std::string value;
      if (Status s = Decode(value_start, raw, &value); !s.ok()) return s;
      node.attributes.emplace_back(std::move(key), std::move(value));
      p = value_end + 1;
    }
    const int id = static_cast<int>(nodes_.size());
    if (!open_.empty()) nodes_[size_t(open_.back())].children.push_back(id);
    nodes_.push_back(std::move(node));
    if (!self_closing) open_.push_back(id);
    return p;
  }

  std::string_view text_;
  std::string who_;
  std::vector<XmlNode> nodes_;
  std::vector<int> open_;
};

const XmlNode* Child(const std::vector<XmlNode>& nodes, const XmlNode& parent,
                     std::string_view name) {
  for (int c : parent.children) {
    if (nodes[size_t(c)].name == name) return &nodes[size_t(c)];
  }
  return nullptr;
}

}  // namespace

Status QtmLabelsOptions::Validate() const {
  switch (bone_index_base) {
    case QtmBoneIndexBase::kAuto:
    case QtmBoneIndexBase::kZero:
    case QtmBoneIndexBase::kOne:
      return Status::Ok();
  }
  return Status::InvalidArgument("QtmLabelsOptions.bone_index_base is not kAuto, kZero or kOne");
}

Result<QtmLabelList> ReadQtmLabelsFromString(std::string_view text, std::string_view name,
                                             const QtmLabelsOptions& options) {
  if (Status s = options.Validate(); !s.ok()) return s;
  const std::string who(name);
  if (TrimWhitespace(text).empty()) return Status::Corrupt(who + ": empty file: no XML");
  auto parsed = XmlParser(text, who).Parse();
  if (!parsed.ok()) return parsed.status();
  const std::vector<XmlNode>& nodes = *parsed;
  auto corrupt = [&](const XmlNode& at, const std::string& what) {
    return Status::Corrupt(who + ":" + std::to_string(LineAt(text, at.offset)) + ": " + what);
  };
  const XmlNode& root = nodes[0];
  if (!root.name.starts_with("QTM_Label_List")) {
    return corrupt(root, "root element <" + root.name + "> is not a QTM label list");
  }
  const XmlNode* trajectories = Child(nodes, root, "Trajectories");
  if (!trajectories) return corrupt(root, "no <Trajectories> in the label list");

  QtmLabelList list;
  std::map<std::string, const XmlNode*> first_named;
  for (int c : trajectories->children) {
    const XmlNode& t = nodes[size_t(c)];
    if (t.name != "Trajectory") continue;
    const XmlNode* n = Child(nodes, t, "Name");
    const std::string_view label = n ? TrimWhitespace(n->text) : std::string_view();
    if (label.empty()) return corrupt(t, "<Trajectory> without a <Name>");
    // A name given twice makes bones ambiguous (AttachSkeleton would map both
    // ends of a bone between the two onto one marker).
    if (auto [it, fresh] = first_named.emplace(std::string(label), &t); !fresh) {
      return corrupt(t, "trajectory name '" + std::string(label) + "' appears twice (first at line " +
                            std::to_string(LineAt(text, it->second->offset)) +
                            "); names must be unique");
    }
    list.labels.emplace_back(label);
  }

  struct RawBone {
    long long low, high;
    const XmlNode* node;
  };
  std::vector<RawBone> raw;
  if (const XmlNode* bones = Child(nodes, root, "Bones")) {
    for (int c : bones->children) {
      const XmlNode& b = nodes[size_t(c)];
      if (b.name != "Bone") continue;
      const XmlNode* index = Child(nodes, b, "Index");
      if (!index) return corrupt(b, "<Bone> without an <Index Low=... High=...>");
      const std::string* low = index->Attribute("Low");
      const std::string* high = index->Attribute("High");
      RawBone r{0, 0, &b};
      if (!low || !high || !ParseIntCell(*low, &r.low) || !ParseIntCell(*high, &r.high)) {
        return corrupt(*index, "<Index> needs integer Low and High attributes");
      }
      raw.push_back(r);
    }
  }
  int base = 0;
  switch (options.bone_index_base) {
    case QtmBoneIndexBase::kZero: base = 0; break;
    case QtmBoneIndexBase::kOne: base = 1; break;
    case QtmBoneIndexBase::kAuto:
      base = std::any_of(raw.begin(), raw.end(),
                         [](const RawBone& r) { return r.low == 0 || r.high == 0; })
                 ? 0
                 : 1;
      break;
  }
  list.index_base = base;
  const long long count = static_cast<long long>(list.labels.size());
  for (const RawBone& r : raw) {
    const long long a = r.low - base, b = r.high - base;
    if (a < 0 || a >= count || b < 0 || b >= count) {
      return corrupt(*r.node, "bone " + std::to_string(r.low) + "-" + std::to_string(r.high) +
                                  " is outside the " + std::to_string(count) + " trajectories (" +
                                  std::to_string(base) + "-based indices)");
    }
    if (a == b) {
      return corrupt(*r.node, "bone " + std::to_string(r.low) + "-" + std::to_string(r.high) +
                                  " connects a marker to itself");
    }
    streaming::Bone bone;
    bone.a = static_cast<int>(a);
    bone.b = static_cast<int>(b);
    list.bones.push_back(bone);
  }
  return list;
}

Result<QtmLabelList> ReadQtmLabelsFile(const std::string& path, const QtmLabelsOptions& options) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  return ReadQtmLabelsFromString(*text, BaseName(path), options);
}

Result<int> AttachSkeleton(const QtmLabelList& list, streaming::Motion* motion) {
  std::map<std::string, int> index;
  for (int m = 0; m < motion->marker_count(); ++m) index.emplace(motion->labels[size_t(m)], m);
  std::vector<streaming::Bone> skeleton;
  std::vector<std::string> missing;
  auto lookup = [&](int i) -> std::optional<int> {
    if (i < 0 || i >= static_cast<int>(list.labels.size())) return std::nullopt;
    auto it = index.find(list.labels[size_t(i)]);
    if (it == index.end()) {
      if (std::find(missing.begin(), missing.end(), list.labels[size_t(i)]) == missing.end()) {
        missing.push_back(list.labels[size_t(i)]);
      }
      return std::nullopt;
    }
    return it->second;
  };
  for (const auto& b : list.bones) {
    auto a = lookup(b.a);
    auto c = lookup(b.b);
    if (a && c && *a == *c) {
      return Status::InvalidArgument("bone " + std::to_string(b.a) + "-" + std::to_string(b.b) +
                                     " maps both ends onto motion marker '" +
                                     motion->labels[size_t(*a)] +
                                     "' (the label list names a marker twice)");
    }
    if (a && c) skeleton.push_back(streaming::Bone{*a, *c, b.length_mm});
  }
  if (!missing.empty()) {
    std::string names;
    for (size_t i = 0; i < missing.size() && i < 10; ++i) names += (i ? ", " : "") + missing[i];
    if (missing.size() > 10) names += ", ...";
    return Status::NotFound(std::to_string(missing.size()) +
                            " skeleton markers are not in the motion: " + names);
  }
  motion->skeleton = std::move(skeleton);
  return static_cast<int>(motion->skeleton.size());
}

}  // namespace mend::client
