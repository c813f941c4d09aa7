"""The real-time control loop (L3): fixed rate, injected clock, watchdog, safety limits, per-tick records."""
