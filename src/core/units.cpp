#include "cannula/core/units.h"

namespace cannula {

std::optional<double> unitInCentimetres(const std::string& name) {
  if (name == "mm") return 0.1;
  if (name == "cm") return 1.0;
  if (name == "m") return 100.0;
  return std::nullopt;
}

}  // namespace cannula
