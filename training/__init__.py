"""Training gesture models (PyTorch, CPU). Imports hmi; hmi never imports this package."""
