#pragma once
// Content hashes for manifests: SHA-256 (OpenSSL), streamed, so multi-GB files are fine.

#include <filesystem>
#include <string>
#include <string_view>

namespace tl::io {

// "sha256:<64 hex digits>" of the file's bytes. Throws tl::Error naming an unreadable file.
std::string hash_file(const std::filesystem::path& path);

// The same for bytes in memory.
std::string hash_bytes(std::string_view bytes);

}  // namespace tl::io
