#!/usr/bin/env bash
# Create .venv and install Roadside with its test extra, from scratch.
# torch first: a plain `torch` requirement resolved before it would pull a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet torch==2.13.0
# every other package at the version the shipped numbers were computed with (requirements.lock)
.venv/bin/python -m pip install --quiet -r requirements.lock
# setuptools warns at length that the data folders (baselines/zoo, envs/suites) look like packages;
# they are package data beside modules of the same name (zoo.py, suites.py), so the warning is noise here
PYTHONWARNINGS=ignore .venv/bin/python -m pip install --quiet --no-deps -e ".[test]"
echo "roadside is set up in .venv ($(.venv/bin/python -c 'import roadside; print(roadside.__version__)'))"
