#!/bin/bash
G=./hs_exp.gen; T=x86-64-linux-avx512_skylake-user_context-no_runtime
n=$1; shift
nice -n 10 $G -g hs_iterate -f $n -o . -e static_library,c_header target=$T variant=jacobi fused=8 "$@"
