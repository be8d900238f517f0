"""exarl: parallel Augmented Random Search for expensive scientific simulations."""
