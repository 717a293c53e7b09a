#include "auth.h"

#include <cctype>
#include <iterator>

namespace lanercnn::server {

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const size_t n = std::max(a.size(), b.size());
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

RpcError WriteAuthorizer::CheckHeader(std::string_view value, bool present) const {
  if (read_only_) return ReadOnly();
  if (token_.empty()) return RpcError{};
  if (!present) {
    return Unauthenticated(
        "this call writes and needs the metadata 'authorization: Bearer <token>'");
  }
  constexpr std::string_view kScheme = "bearer ";
  bool scheme = value.size() > kScheme.size();
  for (size_t i = 0; scheme && i < kScheme.size(); ++i) {
    scheme = std::tolower(static_cast<unsigned char>(value[i])) == kScheme[i];
  }
  if (!scheme) {
    return Unauthenticated("malformed authorization metadata: expected 'Bearer <token>'");
  }
  std::string_view token = value.substr(kScheme.size());
  while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
  while (!token.empty() && token.back() == ' ') token.remove_suffix(1);
  if (!ConstantTimeEquals(token, token_)) return Unauthenticated("wrong bearer token");
  return RpcError{};
}

RpcError WriteAuthorizer::Check(
    const std::multimap<grpc::string_ref, grpc::string_ref>& metadata) const {
  const auto [first, last] = metadata.equal_range("authorization");
  if (first == last) return CheckHeader({}, false);
  if (std::next(first) != last) {
    // Proxies and servers disagree on which of several values counts; a
    // caller that sends two is refused rather than judged by one of them.
    if (read_only_) return ReadOnly();
    if (token_.empty()) return RpcError{};
    return Unauthenticated(
        "malformed authorization metadata: sent more than once; send one 'Bearer <token>'");
  }
  return CheckHeader(std::string_view(first->second.data(), first->second.size()), true);
}

}  // namespace lanercnn::server
