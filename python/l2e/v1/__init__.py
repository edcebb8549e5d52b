"""The l2e.v1 gRPC protocol: messages (``*_pb2``) and stubs (``*_pb2_grpc``).

Every other file of this folder is the unmodified output of the stock tool on
``proto/l2e/v1/*.proto`` (grpcio-tools, the version pinned in
``scripts/python-tests.sh``)::

    python -m grpc_tools.protoc -I proto --python_out=python --pyi_out=python \\
        --grpc_python_out=python proto/l2e/v1/*.proto

The generated modules import each other as ``l2e.v1.*``, which is this
package. ``tests/test_client.py`` regenerates them and fails when they differ
from ``proto/``. They need ``grpcio`` and ``protobuf`` (``pip install
'./python[client]'``); :mod:`l2e.client` is the high-level client on top.
"""
