"""VBT Studio, the product around vbt_core: store, server, cockpit, worker, command line."""
