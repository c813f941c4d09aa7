"""Simulated devices and worlds (L2): physics + tactile rendering behind the device interfaces, scenarios, the Gymnasium environment."""
