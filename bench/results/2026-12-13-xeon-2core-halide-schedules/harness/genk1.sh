#!/bin/bash
# usage: genk1.sh name params...
G=./morph_exp.gen; T=x86-64-linux-avx512_skylake-user_context-no_runtime
n=$1; shift
nice -n 10 $G -g morph -f $n -o . -e static_library,c_header target=$T input.type=float32 "$@"
