"""Fixtures shared by the package's pytest files."""
import pytest


@pytest.fixture(scope='session')
def graph_ready():
    """The whole node graph can run here (roslaunch, the built workspace): else the test fails
    with what is missing (``offline.graph_campaign.check_environment``)."""
    from mecanum_nav.offline import graph_campaign
    try:
        graph_campaign.check_environment()
    except graph_campaign.GraphCaseError as error:
        pytest.fail('the node graph cannot run here: %s' % error)
