"""The full model's physics: rigid body, rotors and mixer, aerodynamics and wind, and their
fixed-step integration."""
