"""The learned model (L3, the only package importing torch): encoders, the differentiable MPC layer, training, evaluation, export."""
