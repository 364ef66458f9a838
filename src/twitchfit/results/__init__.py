"""Result folders, their summary, HTML reports and the parameter database."""
