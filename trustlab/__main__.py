from trustlab.cli import app

app()
