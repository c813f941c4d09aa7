"""Real devices (L3): WSG 50 protocol and client, a protocol-exact simulated WSG 50 server, tactile camera sources, arm interface."""
