"""Command-line interface of tcpest (installed as the import package ``tcpest_cli``)."""
