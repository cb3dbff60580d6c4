#!/usr/bin/env bash
# The project's tests: the Rust workspace (unit, property and multi-process tests), then
# the Python package, built and installed into a virtual environment under target/, and
# its pytest suite (which compares it with the `swarm` binary the first step built).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (at ${SECONDS} s)"
cargo test --release --workspace

echo "== the Python package (at ${SECONDS} s)"
venv=target/python-venv
python3 -m venv "$venv"
# PyRigi is the independent check of infinitesimal rigidity; matplotlib runs the example;
# eclipse-zenoh and rosbags receive and decode what --ros2 publishes (their own Zenoh, CDR
# and ROS 2 type stores, not the runtime's).
"$venv/bin/pip" install --quiet --disable-pip-version-check ./python pytest pandas matplotlib pyrigi \
    eclipse-zenoh rosbags
# The tests import the installed package, never the source folder beside them.
(cd python/tests && "../../$venv/bin/python" -m pytest -q -p no:cacheprovider .)
echo "== tests done in ${SECONDS} s"
