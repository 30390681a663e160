#!/bin/bash
# build.sh NAV2_GIT_DIR OUT_DIR: navigation2's navfn.hpp / navfn.cpp at f4108e5 (read from a clone, not copied
# here) + driver.cpp + the logging/exception stubs, compiled to OUT_DIR/navfn_ref.
set -e
NAV2=$1; OUT=$2; HERE=$(cd $(dirname $0) && pwd); C=f4108e5b1c2bce804a1aa0c7be6673a8eb4a1501
mkdir -p $OUT/include/nav2_navfn_planner
git -C $NAV2 show $C:nav2_navfn_planner/include/nav2_navfn_planner/navfn.hpp > $OUT/include/nav2_navfn_planner/navfn.hpp
git -C $NAV2 show $C:nav2_navfn_planner/src/navfn.cpp > $OUT/navfn.cpp
g++ -O2 -std=c++17 -I$OUT/include -I$HERE/stubs $HERE/driver.cpp $OUT/navfn.cpp -o $OUT/navfn_ref
