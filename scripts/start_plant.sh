#!/usr/bin/env bash
# Start the uuv_plant node alone (e.g. against another pose source); --help for the options.
NODE=uuv_plant MODULE=uuv_plant
source "$(dirname "${BASH_SOURCE[0]}")/_start_node.sh"
