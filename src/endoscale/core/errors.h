#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace endoscale {

// Bad input from a user: an unreadable file, a missing or invalid field, an option out of
// range. The message names the input and what is wrong with it, e.g.
//   "camera.yaml: camera_matrix: fx must be positive, got -3".
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
  // "<where>: <what>"
  InputError(const std::string& where, const std::string& what)
      : std::runtime_error(where + ": " + what) {}
};

// Bad value of one field of an options struct (a Check() of the library): "<Struct>.<field>:
// <problem>", e.g. "RunOptions.every: must be >= 1". Callers with names of their own for the
// fields map them: the CLI prints its flag instead ("--every: must be >= 1").
class OptionError : public InputError {
 public:
  OptionError(const std::string& field, const std::string& problem)
      : InputError(field, problem), field_(field), problem_(problem) {}
  const std::string& field() const { return field_; }      // "RunOptions.every"
  const std::string& problem() const { return problem_; }  // "must be >= 1"

 private:
  std::string field_, problem_;
};

// A broken invariant inside the library (a bug, never a user's mistake).
class InternalError : public std::logic_error {
 public:
  explicit InternalError(const std::string& message) : std::logic_error(message) {}
};

namespace detail {
[[noreturn]] void ThrowCheckFailure(const char* condition, const char* file, int line,
                                    const std::string& message);
}  // namespace detail

}  // namespace endoscale

// ENDOSCALE_CHECK(cond, "message " << value): throws InternalError naming the condition, the
// file and line when `cond` is false. For invariants only: user input is validated with
// InputError.
#define ENDOSCALE_CHECK(condition, message)                                  \
  do {                                                                       \
    if (!(condition)) {                                                      \
      std::ostringstream endoscale_check_stream_;                            \
      endoscale_check_stream_ << message;                                    \
      ::endoscale::detail::ThrowCheckFailure(#condition, __FILE__, __LINE__, \
                                             endoscale_check_stream_.str()); \
    }                                                                        \
  } while (false)
