"""letac."""
