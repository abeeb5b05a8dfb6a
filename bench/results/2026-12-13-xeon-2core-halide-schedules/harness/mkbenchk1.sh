#!/bin/bash
# mkbenchk1.sh out lib1 lib2 ...
out=$1; shift
F=""; R=""
for n in "$@"; do F="$F DECL($n)"; R="$R vs.push_back({\"$n\", [\&] { return $n(const_cast<void*>(uc), in, 2, b, d); }, {}});"; done
HLR=/work/main/.venv/lib/python3.11/site-packages/halide
sed -e "s|^FUNCS|$F|" -e "s|^  REGS|$R|" benchk1.cpp > $out.cpp
g++ -O2 -std=c++17 -I$HLR/include $out.cpp $(for n in "$@"; do echo $n.a; done) rt.a -ldl -lpthread -o $out
