"""The terminal UI (Textual): the operator's console on the field. Only this package imports
textual; it draws what `groundstation.console.operator.Operator` knows and calls its actions."""
