#!/usr/bin/env bash
# Start the uuv_controller node alone (e.g. against another pose source); --help for the options.
NODE=uuv_controller MODULE=uuv_controller
source "$(dirname "${BASH_SOURCE[0]}")/_start_node.sh"
