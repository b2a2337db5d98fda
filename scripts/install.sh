#!/usr/bin/env bash
# Install ctma and its test tools from the project's own files.
# torch comes first as the pinned CPU build when it is missing: a plain torch requirement would pull a
# multi-GB CUDA build on a machine without a GPU.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! python -c "import torch" 2>/dev/null; then
  python -m pip install "torch==2.13.0"
fi
python -m pip install -e ".[test]"
