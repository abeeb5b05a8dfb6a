// daa/daa.h - the whole public API.
#pragma once

#include "daa/context.h"
#include "daa/error.h"
#include "daa/image.h"
#if __has_include("daa/io.h")  // not installed by kernels-only builds (DAA_KERNELS_ONLY)
#include "daa/io.h"
#endif
#include "daa/kernels.h"
#include "daa/synth.h"
