"""The application layer: the study's workflow as notebooks call it, the report, the demo and
the figures that combine several areas. It sits above every area package and below the CLI."""
