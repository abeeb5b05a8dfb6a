// kernels/horn_schunck/horn_schunck.cl - K4 (being written)
__kernel void hs_placeholder(__global float* a) { a[0] = 0.0f; }
