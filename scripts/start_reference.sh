#!/usr/bin/env bash
# Start the uuv_reference node alone (e.g. against another pose source); --help for the options.
NODE=uuv_reference MODULE=uuv_reference
source "$(dirname "${BASH_SOURCE[0]}")/_start_node.sh"
