# Release capeval to PyPI: abi3 wheels (one per platform, CPython 3.11 and later) for
# Linux x86_64/aarch64 (manylinux2014), macOS x86_64/arm64 and Windows x64, and the sdist.
# Every push of a tag v* builds, smoke-tests and publishes them with PyPI's trusted
# publishing (no token: PyPI trusts this workflow of this repository, configured once on
# pypi.org for the project "capeval", environment "pypi"). A manual run builds and tests
# without publishing. The package lives in capeval/, hence `-m capeval/Cargo.toml`.
# This repository's own CI (.ci/run -> .ci/wheel-check) builds the Linux x86_64 wheel the
# same way (maturin --zig instead of the manylinux2014 container) and checks its scores.
name: Release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions:
  contents: read

jobs:
  linux:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.13"
      - name: Build wheel (manylinux2014)
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          manylinux: "2014"
          args: --release --out dist -m capeval/Cargo.toml
          sccache: ${{ !startsWith(github.ref, 'refs/tags/') }}
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-linux-${{ matrix.target }}
          path: dist

  macos:
    strategy:
      matrix:
        include:
          - runner: macos-15-intel
            target: x86_64
          - runner: macos-latest
            target: aarch64
    runs-on: ${{ matrix.runner }}
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.13"
      - name: Build wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist -m capeval/Cargo.toml
          sccache: ${{ !startsWith(github.ref, 'refs/tags/') }}
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-macos-${{ matrix.target }}
          path: dist

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.13"
          architecture: x64
      - name: Build wheel
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --out dist -m capeval/Cargo.toml
          sccache: ${{ !startsWith(github.ref, 'refs/tags/') }}
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-windows-x64
          path: dist

  # Each wheel as a user gets it: pip install with no extras into a fresh venv of each
  # supported Python, then the official demo's sample submission against its references
  # (capeval/examples/), checked against pycocoevalcap 1.2's scores (Java).
  smoke-test:
    needs: [linux, macos, windows]
    strategy:
      fail-fast: false
      matrix:
        platform:
          - { runner: ubuntu-latest, wheels: wheels-linux-x86_64 }
          - { runner: ubuntu-24.04-arm, wheels: wheels-linux-aarch64 }
          - { runner: macos-15-intel, wheels: wheels-macos-x86_64 }
          - { runner: macos-latest, wheels: wheels-macos-aarch64 }
          - { runner: windows-latest, wheels: wheels-windows-x64 }
        python: ["3.11", "3.12", "3.13"]
    runs-on: ${{ matrix.platform.runner }}
    env:
      OFFICIAL_BLEU_4: "0.1908290437674253"
      OFFICIAL_CIDER_D: "0.5997905185184199"
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - uses: actions/download-artifact@v4
        with:
          name: ${{ matrix.platform.wheels }}
          path: dist
      - name: pip install the wheel and score the sample submission
        shell: bash
        run: |
          set -euo pipefail
          python -m venv ../smoke-venv   # beside the checkout: nothing of it on sys.path
          bin=../smoke-venv/bin; [ -d "$bin" ] || bin=../smoke-venv/Scripts   # Windows
          "$bin/python" -m pip install --disable-pip-version-check dist/*.whl
          "$bin/capeval" score --json --metrics bleu,rouge_l,cider_d \
            capeval/examples/captions_val2014_fakecap1000_refs.json \
            capeval/examples/results_val2014_fakecap1000.json > ../scores.json
          "$bin/python" -c '
          import json, os, sys
          scores = json.load(open(sys.argv[1]))["scores"]
          for key, official in [("Bleu_4", "OFFICIAL_BLEU_4"), ("CIDEr", "OFFICIAL_CIDER_D")]:
              if abs(scores[key] - float(os.environ[official])) > 1e-12:
                  sys.exit(f"{key} {scores[key]!r} is not the official {os.environ[official]}")
          print(scores)
          ' ../scores.json

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - name: The tag is the package version
        if: startsWith(github.ref, 'refs/tags/')
        shell: bash
        run: |
          version="$(python3 -c 'import tomllib; print(tomllib.load(open("capeval/Cargo.toml", "rb"))["workspace"]["package"]["version"])')"
          if [ "v$version" != "$GITHUB_REF_NAME" ]; then
            echo "::error::tag $GITHUB_REF_NAME but capeval/Cargo.toml says version $version"
            exit 1
          fi
      - name: Build sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist -m capeval/Cargo.toml
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-sdist
          path: dist

  publish:
    name: Publish to PyPI
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [linux, macos, windows, smoke-test, sdist]
    runs-on: ubuntu-latest
    environment:
      name: pypi
      url: https://pypi.org/project/capeval/
    permissions:
      id-token: write  # trusted publishing: PyPI exchanges this OIDC token for an upload token
    steps:
      - uses: actions/download-artifact@v4
        with:
          pattern: wheels-*
          merge-multiple: true
          path: dist
      - name: Publish
        uses: pypa/gh-action-pypi-publish@release/v1
        with:
          packages-dir: dist
