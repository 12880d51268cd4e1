"""The `csfd` command line as a user meets it: processes, exit codes, one error line."""
