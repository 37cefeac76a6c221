#include "cannula/core/error.h"

namespace cannula {

void throwInputError(const std::string& file, const std::string& where, const std::string& what) {
  std::string message;
  if (!file.empty()) message += file + ": ";
  if (!where.empty()) message += where + ": ";
  message += what;
  // One line, whatever the parts held.
  for (char& c : message)
    if (c == '\n' || c == '\r') c = ' ';
  throw InputError(message);
}

}  // namespace cannula
