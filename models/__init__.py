"""The bundled models, installed with pwsys as the package ``pwsys.models``
(``pwsys models`` lists them; ``pwsys.load("driveline")`` loads one by name)."""
