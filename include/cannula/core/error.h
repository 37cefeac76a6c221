/// @file
/// Errors raised for bad input (files, keys, arguments). Expected numerical
/// outcomes (no convergence, unreachable target) are statuses, never errors.
#pragma once

#include <stdexcept>
#include <string>

namespace cannula {

/// Bad input: an unreadable file, invalid JSON, a missing or wrong-typed key,
/// a non-finite number, a degenerate mesh. `what()` is one line that names the
/// file and the key or line; the command line prints it and exits with 2.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

/// Throws an InputError reading "FILE: WHERE: WHAT" (parts left empty are
/// omitted). The one helper every loader uses, so messages look alike.
[[noreturn]] void throwInputError(const std::string& file, const std::string& where,
                                  const std::string& what);

}  // namespace cannula
