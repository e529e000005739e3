import visuomotor


def test_package_imports_and_reports_its_version():
    assert visuomotor.__version__.count(".") == 2
