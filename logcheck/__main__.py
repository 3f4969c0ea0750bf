from logcheck.cli import run

run()
