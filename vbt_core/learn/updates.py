"""Algorithm name -> its jitted update(agent, batch, config) -> (agent, metrics)."""

from vbt_core.learn import awac, bc, iql

UPDATES = {"bc": bc.update, "awac": awac.update, "iql": iql.update}
