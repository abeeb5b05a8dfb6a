// host/src/access.h - the library's own way into a Context and an Image: the backend behind
// a context and the buffer behind an image. Internal (not installed, not exported): for the
// host, the backends' glue and the tests, which link the library's objects directly.
#pragma once

#include "daa/context.h"

namespace daa::detail {

class Backend;
struct Buffer;

struct Access {
  static Backend& backend(Context& context);
  static Buffer& buffer(const Image& image);
};

/// The backend behind `context`.
inline Backend& backend_of(Context& context) { return Access::backend(context); }
/// The backend buffer behind `image` (throws invalid_argument when the image is empty).
inline Buffer& buffer_of(const Image& image) { return Access::buffer(image); }

}  // namespace daa::detail
