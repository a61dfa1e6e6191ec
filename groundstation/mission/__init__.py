"""Mission files: their format (`schema`), their checks (`checks`) and flying them (`runner`)."""
