"""The built-in suites' generators, their phrase templates, the variant makers and suite verification."""
