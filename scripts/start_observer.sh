#!/usr/bin/env bash
# Start the uuv_observer node alone (e.g. against another pose source); --help for the options.
NODE=uuv_observer MODULE=uuv_observer
source "$(dirname "${BASH_SOURCE[0]}")/_start_node.sh"
