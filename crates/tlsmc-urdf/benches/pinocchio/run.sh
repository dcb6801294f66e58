#!/usr/bin/env bash
# Builds and runs bench.cpp against the `pin` wheel's Pinocchio (with Eigen and the urdfdom
# headers from `cmeel-eigen` and `cmeel-urdfdom-headers`): `bash run.sh PYTHON` where PYTHON
# has those three packages. Takes minutes; not part of the test suite.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
models="$here/../../../../python/tlsmc/models"
python="${1:-python3}"
prefix="$("$python" -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__path__[0]), "cmeel.prefix"))')"
out="${TMPDIR:-/tmp}/tlsmc-pinocchio-bench"
# The definitions Pinocchio's CMake targets export (its joint variant needs the larger Boost
# limits); the algorithms come from the wheel's own compiled instantiations.
defs="-DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0"
# The wheel is built with 16-byte Eigen alignment; match it or the model's destructor crashes.
g++ -std=c++17 -O3 -DNDEBUG ${MARCH:-} -DEIGEN_MAX_ALIGN_BYTES=16 -DEIGEN_MALLOC_ALREADY_ALIGNED=1 \
  $defs -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" -I"$prefix/include/urdfdom" "$here/bench.cpp" -o "$out" \
  -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_default -lpinocchio_parsers -lboost_filesystem
"$out" ur5 "$models/ur5/ur5.urdf" panda "$models/panda/panda.urdf" iiwa "$models/iiwa/iiwa.urdf"
