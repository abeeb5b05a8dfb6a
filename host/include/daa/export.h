// daa/export.h - what libdaa exports. The library is built with hidden visibility
// (-fvisibility=hidden): only declarations marked DAA_API are part of its ABI; everything in
// host/src and backends/ stays internal to the shared object.
#pragma once

#if defined(_WIN32)
#define DAA_API
#else
#define DAA_API __attribute__((visibility("default")))
#endif

// For the definitions of a DAA_API class's private nested classes (its Impl): members of a
// nested class take the enclosing class's visibility unless told otherwise.
#if defined(_WIN32)
#define DAA_LOCAL
#else
#define DAA_LOCAL __attribute__((visibility("hidden")))
#endif
