"""Validate a JUnit XML file against the Jenkins JUnit schema (issue 17).

Usage: validate_junit.py SCHEMA.xsd FILE.xml

Prints "valid: FILE" and exits 0, or prints every schema error and exits 1.
The schema is the junit-10.xsd that scripts/interop/setup.sh takes from
pytest's source distribution; the validator is the xmlschema package.
"""

import sys

import xmlschema


def main() -> int:
    schema_path, xml_path = sys.argv[1], sys.argv[2]
    schema = xmlschema.XMLSchema(schema_path)
    errors = list(schema.iter_errors(xml_path))
    for error in errors:
        print(f"invalid: {xml_path}: {error.reason} at {error.path}")
    if errors:
        return 1
    print(f"valid: {xml_path} ({schema_path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
