from stressgrid.cli import console

console()
