#!/bin/bash
out=$1; shift
F=""; R=""
for n in "$@"; do F="$F DECL($n)"; R="$R vs.push_back({\"$n\", [\&] { return $n(nullptr, ix, iy, it, rd, u, v, 1.0f, u2, v2); }, {}, {}});"; done
HLR=/work/main/.venv/lib/python3.11/site-packages/halide
sed -e "s|^FUNCS|$F|" -e "s|^  REGS|$R|" benchk4.cpp > $out.cpp
g++ -O2 -std=c++17 -I$HLR/include $out.cpp $(for n in "$@"; do echo $n.a; done) k4_ref1.a rt.a -ldl -lpthread -o $out
