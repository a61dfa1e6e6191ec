"""The console's modal screens: help, confirmation, parameter."""
