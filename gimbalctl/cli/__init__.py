from gimbalctl.cli.parser import main

__all__ = ["main"]
