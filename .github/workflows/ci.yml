# CI for both install paths.
#   pip-path: the README's test command on Ubuntu 24.04 with Python 3.12 (ROS 2 from PyPI wheels).
#   ros:      a full ROS 2 Jazzy install (docker/Dockerfile on ros:jazzy-ros-base): hadolint,
#             colcon test + colcon test-result, then one recorded closed-loop run of the node
#             graph (docker/compose.yaml) and `ros2 bag info` on the bag it wrote.
name: CI

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:

concurrency:
  group: ci-${{ github.ref }}
  cancel-in-progress: true

jobs:
  pip-path:
    name: pip path (./run.sh test)
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: '3.12'
      - name: Test
        run: ./run.sh test

  ros:
    name: ROS 2 Jazzy (Docker)
    runs-on: ubuntu-24.04
    timeout-minutes: 90
    env:
      CG_DURATION_S: '10.0'
      CG_BAG: ci_closed_loop
    steps:
      - uses: actions/checkout@v4
      - name: hadolint
        uses: hadolint/hadolint-action@v3.1.0
        with:
          dockerfile: docker/Dockerfile
      - name: Build the images
        run: |
          docker build -f docker/Dockerfile --target build -t cg-mrac:test .
          docker build -f docker/Dockerfile --target runtime -t cg-mrac:jazzy .
      - name: colcon test
        run: >-
          docker run --rm cg-mrac:test bash -c
          "python3 -m colcon test --base-paths src --event-handlers console_cohesion+
          && python3 -m colcon test-result --verbose"
      - name: Recorded closed-loop run
        run: |
          mkdir -p bags
          docker compose -f docker/compose.yaml up --no-build --abort-on-container-exit --exit-code-from plant
          docker run --rm -v "$PWD/bags:/bags" cg-mrac:jazzy ros2 bag info "/bags/$CG_BAG"
      - name: Keep the bag
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: closed-loop-bag
          path: bags/
          if-no-files-found: warn
