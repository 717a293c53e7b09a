// Thin RAII helpers over the SQLite C API, returning absl::Status.
// Private to mapdb: only prepared statements with bound parameters.
//
// Every SQL text the store runs is a SqlText, which can only be made from a
// string literal or a constexpr char array at compile time. Map ids, file
// names and every other value a caller (or a remote request) supplies can
// therefore only reach SQLite as a bound parameter, never as SQL text.
#ifndef LANERCNN_MAPDB_SQLITE_UTIL_H_
#define LANERCNN_MAPDB_SQLITE_UTIL_H_

#include <sqlite3.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>

#include "absl/status/status.h"
#include "absl/strings/str_format.h"

namespace lanercnn::mapdb::sqlite {

// SQL text fixed when the program is compiled (see the file comment).
class SqlText {
 public:
  template <size_t N>
  consteval SqlText(const char (&text)[N]) : text_(text) {}  // NOLINT: implicit by design.
  const char* c_str() const { return text_; }

 private:
  const char* text_;
};
static_assert(!std::is_constructible_v<SqlText, const char*>, "no SQL text from a runtime pointer");
static_assert(!std::is_constructible_v<SqlText, std::string>, "no SQL text from a runtime string");
static_assert(!std::is_constructible_v<SqlText, std::string_view>, "no SQL text from a view");

inline absl::Status Error(sqlite3* db, std::string_view what) {
  const int code = sqlite3_extended_errcode(db);
  std::string msg = absl::StrFormat("%s: %s (sqlite code %d)", what, sqlite3_errmsg(db), code);
  switch (code & 0xff) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return absl::UnavailableError(msg);
    case SQLITE_FULL: return absl::ResourceExhaustedError(msg);
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_CANTOPEN:
    case SQLITE_AUTH: return absl::PermissionDeniedError(msg);
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB: return absl::DataLossError(msg);
    case SQLITE_IOERR:
      // A failed write is most often a full disk or a file-size limit; the
      // transaction is rolled back, so say that the store is unchanged.
      if (code == SQLITE_IOERR_WRITE || code == SQLITE_IOERR_FSYNC ||
          code == SQLITE_IOERR_TRUNCATE) {
        return absl::ResourceExhaustedError(
            msg + ": the store's file could not be written (disk full, file-size limit or failing "
                  "device?); the transaction was rolled back");
      }
      return absl::InternalError(msg);
    default: return absl::InternalError(msg);
  }
}

class Statement {
 public:
  Statement() = default;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement(Statement&& o) noexcept : db_(o.db_), stmt_(o.stmt_) { o.stmt_ = nullptr; }
  Statement& operator=(Statement&& o) noexcept {
    std::swap(db_, o.db_);
    std::swap(stmt_, o.stmt_);
    return *this;
  }
  ~Statement() { sqlite3_finalize(stmt_); }

  absl::Status Prepare(sqlite3* db, SqlText sql) {
    db_ = db;
    sqlite3_finalize(stmt_);
    stmt_ = nullptr;
    if (sqlite3_prepare_v3(db, sql.c_str(), -1, SQLITE_PREPARE_PERSISTENT, &stmt_, nullptr) !=
        SQLITE_OK) {
      return Error(db, absl::StrFormat("prepare '%s'", sql.c_str()));
    }
    return absl::OkStatus();
  }
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  void Bind(int i, int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void Bind(int i, int v) { sqlite3_bind_int(stmt_, i, v); }
  void Bind(int i, double v) { sqlite3_bind_double(stmt_, i, v); }
  void Bind(int i, std::string_view v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
  }
  void BindBlob(int i, const void* data, size_t n) {
    sqlite3_bind_blob(stmt_, i, data, static_cast<int>(n), SQLITE_TRANSIENT);
  }
  void BindNull(int i) { sqlite3_bind_null(stmt_, i); }

  // Returns true for a row, false when done.
  absl::StatusOr<bool> Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    return Error(db_, absl::StrFormat("step '%s'", sqlite3_sql(stmt_)));
  }
  absl::Status Run() {
    auto r = Step();
    if (!r.ok()) return r.status();
    return absl::OkStatus();
  }

  int64_t Int(int c) const { return sqlite3_column_int64(stmt_, c); }
  double Double(int c) const { return sqlite3_column_double(stmt_, c); }
  bool IsNull(int c) const { return sqlite3_column_type(stmt_, c) == SQLITE_NULL; }
  std::string Text(int c) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, c));
    return p ? std::string(p, sqlite3_column_bytes(stmt_, c)) : std::string();
  }
  std::string_view Blob(int c) const {
    const auto* p = static_cast<const char*>(sqlite3_column_blob(stmt_, c));
    return p ? std::string_view(p, sqlite3_column_bytes(stmt_, c)) : std::string_view();
  }

 private:
  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
};

// Runs SQL text that we wrote ourselves (schema, pragmas, BEGIN/COMMIT).
inline absl::Status Exec(sqlite3* db, SqlText sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    absl::Status s = Error(db, absl::StrFormat("exec '%s'", sql.c_str()));
    sqlite3_free(err);
    return s;
  }
  return absl::OkStatus();
}

}  // namespace lanercnn::mapdb::sqlite

#endif  // LANERCNN_MAPDB_SQLITE_UTIL_H_
