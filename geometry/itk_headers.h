// Private to the geometry layer: the ITK headers cannula uses (the reader's
// in labelmap_itk.cpp, the test suite's writer's), included only from here.
//
// Debian's ITK 5.2 ships the compiler feature table of GCC only
// (itk_compiler_detection.h includes compilers/ITK_COMPILER_INFO_GNU_CXX.h
// and stops with "Unsupported compiler" for any other), so clang (the fuzz
// build, clang-14) cannot include them as they are. Under clang, that one
// header is included first with clang's own macros hidden: it then takes
// the GCC 12 table, whose features (C++11 to 17 language features, all of
// which clang 14 has) set the same ITK_COMPILER_CXX_* macros a GCC 12 build
// sees, so the ITK types and inline code are the ones the library was built
// with. The macros are restored at once: everything else, the standard
// headers included (all included before, so their guards hold), sees the
// real compiler. GCC includes the headers unchanged.
#pragma once

#include <algorithm>
#include <atomic>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <functional>
#include <iostream>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#if defined(__clang__)
#pragma push_macro("__clang__")
#pragma push_macro("__GNUC__")
#pragma push_macro("__GNUC_MINOR__")
#pragma clang diagnostic push
#pragma clang diagnostic ignored "-Wbuiltin-macro-redefined"
#undef __clang__
#undef __GNUC__
#undef __GNUC_MINOR__
#define __GNUC__ 12
#define __GNUC_MINOR__ 2
#include <itk_compiler_detection.h>
#pragma clang diagnostic pop
#pragma pop_macro("__GNUC_MINOR__")
#pragma pop_macro("__GNUC__")
#pragma pop_macro("__clang__")
#endif

#include <itkImage.h>
#include <itkImageFileReader.h>
#include <itkImageFileWriter.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>
#include <itkVector.h>
