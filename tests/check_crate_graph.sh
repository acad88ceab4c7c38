#!/usr/bin/env bash
# Fails if the sequence crate depends on another isotherm crate, or if a SLAM crate depends
# on the simulator (it must run on real recordings and never see ground truth).
set -euo pipefail
cd "$(dirname "$0")/.."
if grep -E '^isotherm-' sequence/Cargo.toml; then echo "sequence must not depend on isotherm crates"; exit 1; fi
if [ -f slam/Cargo.toml ] && grep -E '^isotherm-sim' slam/Cargo.toml; then echo "slam must not depend on the simulator"; exit 1; fi
# Transitive dependencies too (cargo tree resolves the whole graph, offline).
if cargo tree --offline -q -p isotherm-slam -e normal,build --prefix none | grep -q '^isotherm-sim '; then
    echo "slam must not depend on the simulator, even indirectly"; exit 1
fi
if cargo tree --offline -q -p isotherm-sequence -e normal,build --prefix none | grep -E '^isotherm-(sim|slam) '; then
    echo "sequence must not depend on isotherm crates"; exit 1
fi
echo "crate graph ok"
