#!/usr/bin/env bash
# Start the recorder alone: it records the section-4 topics into --run-dir DIR; --help for the options.
NODE=uuv_recorder MODULE=uuv_sim.recorder
source "$(dirname "${BASH_SOURCE[0]}")/_start_node.sh"
