"""Real devices (L3): WSG 50 protocol and client, a simulated WSG 50 server, tactile cameras, arms."""
