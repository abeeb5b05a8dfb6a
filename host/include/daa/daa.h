// daa/daa.h - the whole public API.
#pragma once

#include "daa/context.h"
#include "daa/error.h"
#include "daa/image.h"
#include "daa/io.h"
#include "daa/kernels.h"
#include "daa/synth.h"
