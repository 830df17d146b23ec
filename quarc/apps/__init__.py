"""Applications built on the library: the commands, the web app, and what runs them."""
