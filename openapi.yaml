openapi: 3.1.0
info:
  title: yarnfit
  description: 'Fit procedural yarn models (Zhao, Luan and Bala, SIGGRAPH 2016) to measured fiber

    curves, keep a library of yarns, and stream fiber geometry generated from them.

    Write endpoints need an API key in `X-API-Key` (`yarnfit apikey create NAME`).

    Errors are `{"error": {"code", "message", "field"?}}`.

    '
  version: 0.1.0
paths:
  /fits:
    post:
      tags:
      - fits
      summary: Upload measured fibers and queue a fit
      operationId: create_fit_fits_post
      parameters:
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/Body_create_fit_fits_post'
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '200':
          description: the same upload was already queued
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
    get:
      tags:
      - fits
      summary: Your fit jobs, newest first
      operationId: list_fits_fits_get
      parameters:
      - name: state
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - queued
            - running
            - succeeded
            - failed
            type: string
          - type: 'null'
          title: State
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 200
          minimum: 1
          default: 50
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000000000
          minimum: 0
          default: 0
          title: Offset
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobPage'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /fits/{job_id}:
    get:
      tags:
      - fits
      summary: One of your fit jobs
      operationId: get_fit_fits__job_id__get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns:
    get:
      tags:
      - yarns
      summary: List yarns (presets and everyone's)
      operationId: list_yarns_yarns_get
      parameters:
      - name: material
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          description: exact material
          title: Material
        description: exact material
      - name: material_contains
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          description: part of the material
          title: Material Contains
        description: part of the material
      - name: name
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 200
          - type: 'null'
          description: part of the name
          title: Name
        description: part of the name
      - name: source
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - preset
            - fit
            - created
            - derived
            type: string
          - type: 'null'
          title: Source
      - name: sort
        in: query
        required: false
        schema:
          enum:
          - created
          - -created
          - name
          - -name
          - material
          - -material
          - plies
          - -plies
          - fibers_per_ply
          - -fibers_per_ply
          - ply_pitch
          - -ply_pitch
          - hair_density
          - -hair_density
          type: string
          description: created, name, material, plies, fibers_per_ply, ply_pitch or hair_density; a leading
            - sorts descending
          default: created
          title: Sort
        description: created, name, material, plies, fibers_per_ply, ply_pitch or hair_density; a leading
          - sorts descending
      - name: plies_min
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Plies Min
      - name: plies_max
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Plies Max
      - name: fibers_per_ply_min
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Fibers Per Ply Min
      - name: fibers_per_ply_max
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Fibers Per Ply Max
      - name: ply_pitch_min
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Ply Pitch Min
      - name: ply_pitch_max
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Ply Pitch Max
      - name: hair_density_min
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Hair Density Min
      - name: hair_density_max
        in: query
        required: false
        schema:
          anyOf:
          - type: number
          - type: 'null'
          title: Hair Density Max
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 200
          minimum: 1
          default: 50
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000000000
          minimum: 0
          default: 0
          title: Offset
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/YarnPage'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
    post:
      tags:
      - yarns
      summary: Create a yarn from parameters
      operationId: create_yarn_yarns_post
      parameters:
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/YarnCreate'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/YarnOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/materials:
    get:
      tags:
      - yarns
      summary: The library's materials containing a text, most used first
      operationId: list_materials_yarns_materials_get
      parameters:
      - name: contains
        in: query
        required: false
        schema:
          type: string
          maxLength: 100
          description: part of the material
          default: ''
          title: Contains
        description: part of the material
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 100
          minimum: 1
          default: 20
          title: Limit
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/MaterialPage'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/{yarn_id}:
    get:
      tags:
      - yarns
      summary: One yarn
      operationId: get_yarn_yarns__yarn_id__get
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/YarnOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
    patch:
      tags:
      - yarns
      summary: Rename one of your yarns or change its notes
      operationId: patch_yarn_yarns__yarn_id__patch
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/YarnUpdate'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/YarnOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
    delete:
      tags:
      - yarns
      summary: Delete one of your yarns
      operationId: delete_yarn_yarns__yarn_id__delete
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '204':
          description: Successful Response
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/{yarn_id}/derive:
    post:
      tags:
      - yarns
      summary: An edited copy of a yarn, linked to it (Fig. 17)
      operationId: derive_yarn_yarns__yarn_id__derive_post
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/YarnDerive'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/YarnOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/{yarn_id}/params:
    get:
      tags:
      - yarns
      summary: The parameter set (JSON, or the authors' file)
      operationId: get_params_yarns__yarn_id__params_get
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: format
        in: query
        required: false
        schema:
          enum:
          - json
          - authors
          type: string
          default: json
          title: Format
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
            text/plain: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/{yarn_id}/report:
    get:
      tags:
      - yarns
      summary: The fit report of a fitted yarn
      operationId: get_report_yarns__yarn_id__report_get
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                type: object
                additionalProperties: true
                title: Response Get Report Yarns  Yarn Id  Report Get
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /yarns/{yarn_id}/geometry:
    get:
      tags:
      - yarns
      summary: Streamed fiber geometry of a straight yarn
      operationId: get_geometry_yarns__yarn_id__geometry_get
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: length
        in: query
        required: false
        schema:
          type: number
          maximum: 100000.0
          exclusiveMinimum: 0
          description: sample length along z, cm
          default: 1.0
          title: Length
        description: sample length along z, cm
      - name: spacing
        in: query
        required: false
        schema:
          type: number
          maximum: 10.0
          exclusiveMinimum: 1.0e-05
          description: vertex spacing along z, cm
          default: 0.01
          title: Spacing
        description: vertex spacing along z, cm
      - name: seed
        in: query
        required: false
        schema:
          type: integer
          maximum: 4294967295
          minimum: 0
          default: 1
          title: Seed
      - name: format
        in: query
        required: false
        schema:
          type: string
          maxLength: 20
          description: bcc, txt, obj, ply, mitsuba, usd (OpenUSD BasisCurves, .usdc) or usda (the same
            as text)
          default: bcc
          title: Format
        description: bcc, txt, obj, ply, mitsuba, usd (OpenUSD BasisCurves, .usdc) or usda (the same as
          text)
      - name: if-none-match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-None-Match
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
            application/octet-stream: {}
            text/plain: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '304':
          description: Not modified (If-None-Match matched the ETag)
  /yarns/{yarn_id}/preview.png:
    get:
      tags:
      - previews
      summary: A Mitsuba 3 preview render of the yarn (cached)
      operationId: get_preview_yarns__yarn_id__preview_png_get
      parameters:
      - name: yarn_id
        in: path
        required: true
        schema:
          type: string
          title: Yarn Id
      - name: width
        in: query
        required: false
        schema:
          type: integer
          maximum: 1024
          minimum: 16
          description: image width, pixels
          default: 512
          title: Width
        description: image width, pixels
      - name: height
        in: query
        required: false
        schema:
          type: integer
          maximum: 1024
          minimum: 16
          description: image height, pixels
          default: 256
          title: Height
        description: image height, pixels
      - name: spp
        in: query
        required: false
        schema:
          type: integer
          maximum: 256
          minimum: 1
          description: samples per pixel
          default: 32
          title: Spp
        description: samples per pixel
      - name: length
        in: query
        required: false
        schema:
          type: number
          maximum: 5.0
          exclusiveMinimum: 0
          description: length of yarn shown, cm
          default: 1.0
          title: Length
        description: length of yarn shown, cm
      - name: seed
        in: query
        required: false
        schema:
          type: integer
          maximum: 4294967295
          minimum: 0
          description: generator and sampler seed
          default: 0
          title: Seed
        description: generator and sampler seed
      - name: model
        in: query
        required: false
        schema:
          type: string
          maxLength: 20
          description: fiber (Chiang et al. 2016) or principled
          default: fiber
          title: Model
        description: fiber (Chiang et al. 2016) or principled
      - name: material
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 20
          - type: 'null'
          description: 'cotton, rayon, silk or polyester (default: the yarn''s material)'
          title: Material
        description: 'cotton, rayon, silk or polyester (default: the yarn''s material)'
      - name: color
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 20
          - type: 'null'
          description: 'fiber colour, #rrggbb (default: the yarn''s look)'
          title: Color
        description: 'fiber colour, #rrggbb (default: the yarn''s look)'
      - name: if-none-match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-None-Match
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key, optional here
          title: X-Api-Key
        description: API key, optional here
      responses:
        '200':
          description: The PNG; ETag = its cache key
          content:
            image/png: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '202':
          description: Rendering; ask again after Retry-After s
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PreviewPending'
        '304':
          description: Not modified (If-None-Match matched the ETag)
  /previews:
    post:
      tags:
      - previews
      summary: A Mitsuba 3 preview of parameters not saved as a yarn (cached)
      operationId: post_preview_previews_post
      parameters:
      - name: if-none-match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-None-Match
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key, optional here
          title: X-Api-Key
        description: API key, optional here
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/DraftPreview'
      responses:
        '200':
          description: The PNG; ETag = its cache key
          content:
            image/png: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '202':
          description: Rendering; ask again after Retry-After s
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PreviewPending'
        '304':
          description: Not modified (If-None-Match matched the ETag)
  /textiles/{job_id}/preview.png:
    get:
      tags:
      - previews
      summary: A Mitsuba 3 render of a view of the textile's fibers (cached)
      operationId: get_textile_preview_textiles__job_id__preview_png_get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: width
        in: query
        required: false
        schema:
          type: integer
          maximum: 2048
          minimum: 16
          description: image width, pixels
          default: 512
          title: Width
        description: image width, pixels
      - name: height
        in: query
        required: false
        schema:
          type: integer
          maximum: 2048
          minimum: 16
          description: image height, pixels
          default: 384
          title: Height
        description: image height, pixels
      - name: spp
        in: query
        required: false
        schema:
          type: integer
          maximum: 1024
          minimum: 1
          description: samples per pixel
          default: 32
          title: Spp
        description: samples per pixel
      - name: seed
        in: query
        required: false
        schema:
          type: integer
          maximum: 4294967295
          minimum: 0
          description: pixel sampler seed
          default: 0
          title: Seed
        description: pixel sampler seed
      - name: model
        in: query
        required: false
        schema:
          type: string
          maxLength: 20
          description: fiber or principled
          default: fiber
          title: Model
        description: fiber or principled
      - name: material
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 20
          - type: 'null'
          description: 'cotton, rayon, silk or polyester (default: each yarn''s)'
          title: Material
        description: 'cotton, rayon, silk or polyester (default: each yarn''s)'
      - name: color
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 20
          - type: 'null'
          description: 'fiber colour, #rrggbb (default: each yarn''s look)'
          title: Color
        description: 'fiber colour, #rrggbb (default: each yarn''s look)'
      - name: origin
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          description: camera position x,y,z (cm); with target
          title: Origin
        description: camera position x,y,z (cm); with target
      - name: target
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          description: camera look-at point x,y,z (cm)
          title: Target
        description: camera look-at point x,y,z (cm)
      - name: fov
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            exclusiveMaximum: 180
            exclusiveMinimum: 0
          - type: 'null'
          description: field of view across the width, degrees
          title: Fov
        description: field of view across the width, degrees
      - name: if-none-match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-None-Match
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: The PNG; ETag = its cache key
          content:
            image/png: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '202':
          description: Rendering; ask again after Retry-After s
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PreviewPending'
        '304':
          description: Not modified (If-None-Match matched the ETag)
  /sketch:
    post:
      tags:
      - sketch
      summary: A piece of fibers, p(R) (Eq. 1) and the migration curve (Eq. 3) of parameters
      operationId: post_sketch_sketch_post
      parameters:
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key, optional here
          title: X-Api-Key
        description: API key, optional here
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SketchIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SketchOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          description: 'without an API key: the address used its CPU time for sketches; Retry-After'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
  /textiles:
    post:
      tags:
      - textiles
      summary: Upload yarn centre curves and queue their population with fibers
      operationId: create_textile_textiles_post
      parameters:
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      requestBody:
        required: true
        content:
          multipart/form-data:
            schema:
              $ref: '#/components/schemas/Body_create_textile_textiles_post'
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TextileOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          description: 'over a limit: the upload''s bytes or curves, or surely the fiber vertices or the
            file''s bytes (counted from below, from the control points; the planner applies the exact
            limits), or the key''s budget of bytes in flight; the message names the count and the limit'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          description: the key's textile jobs in flight fill its budget of jobs or bytes; Retry-After
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
    get:
      tags:
      - textiles
      summary: Your textile jobs, newest first
      operationId: list_textiles_textiles_get
      parameters:
      - name: state
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - queued
            - planning
            - running
            - succeeded
            - failed
            - cancelled
            type: string
          - type: 'null'
          title: State
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 200
          minimum: 1
          default: 50
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000000000
          minimum: 0
          default: 0
          title: Offset
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TextilePage'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /textiles/{job_id}:
    get:
      tags:
      - textiles
      summary: One of your textile jobs
      operationId: get_textile_textiles__job_id__get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TextileOut'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
    delete:
      tags:
      - textiles
      summary: Cancel a textile job that has not ended (it stays, cancelled); delete an ended one and
        its files
      operationId: delete_textile_textiles__job_id__delete
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '204':
          description: Successful Response
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /textiles/{job_id}/runs:
    get:
      tags:
      - textiles
      summary: The runs of one of your textile jobs, in curve order, in pages
      description: 'Each run of consecutive curves of one yarn: its curves, yarn, scale, seed and, once
        the job is planned, the fibers it makes in the file.'
      operationId: get_textile_runs_textiles__job_id__runs_get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000
          minimum: 1
          default: 100
          title: Limit
      - name: offset
        in: query
        required: false
        schema:
          type: integer
          maximum: 1000000000
          minimum: 0
          default: 0
          title: Offset
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RunPage'
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
  /textiles/{job_id}/geometry:
    get:
      tags:
      - textiles
      summary: The populated textile as one file (resumable)
      operationId: get_textile_geometry_textiles__job_id__geometry_get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: range
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: bytes=FIRST-LAST, FIRST- or -SUFFIX
          title: Range
        description: bytes=FIRST-LAST, FIRST- or -SUFFIX
      - name: if-range
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-Range
      - name: if-none-match
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: If-None-Match
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
            application/octet-stream: {}
            text/plain: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '206':
          description: the requested byte range
        '304':
          description: Not modified (If-None-Match matched the ETag)
        '409':
          description: the job has not succeeded (yet)
        '416':
          description: the range lies outside the file
  /textiles/{job_id}/yarns:
    get:
      tags:
      - textiles
      summary: The yarn of every fiber of the job's file (JSON)
      description: 'The yarns file beside the geometry (core.formats.fiber_yarns): runs of consecutive
        fibers that share a yarn, with their centre curves; what BCC and the text formats cannot carry.
        Known once the job is planned.'
      operationId: get_textile_yarns_textiles__job_id__yarns_get
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: x-api-key
        in: header
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          description: API key (`yarnfit apikey create NAME`)
          title: X-Api-Key
        description: API key (`yarnfit apikey create NAME`)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema: {}
        '400':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Bad Request
        '401':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unauthorized
        '403':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Forbidden
        '404':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Not Found
        '413':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Request Entity Too Large
        '422':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Unprocessable Entity
        '429':
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
          description: Too Many Requests
        '409':
          description: the job is not planned (yet)
  /health:
    get:
      tags:
      - health
      summary: Database, broker, worker and blob store
      operationId: health_health_get
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
        '503':
          description: the database or the broker is down, or the blob store takes no writes
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
components:
  schemas:
    Body_create_fit_fits_post:
      properties:
        fibers:
          items:
            type: string
            format: binary
            contentMediaType: application/octet-stream
          type: array
          title: Fibers
          description: fiber-curve files (any format the core reads)
        ply_centers:
          anyOf:
          - items:
              type: string
              format: binary
              contentMediaType: application/octet-stream
            type: array
          - type: 'null'
          title: Ply Centers
          description: optional ply-centre curves
        plies:
          anyOf:
          - type: integer
            maximum: 16.0
            minimum: 2.0
          - type: 'null'
          title: Plies
          description: K, if known; the fitter fits 2 or more plies
        name:
          anyOf:
          - type: string
            maxLength: 200
            minLength: 1
          - type: 'null'
          title: Name
        material:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          title: Material
        notes:
          type: string
          maxLength: 10000
          title: Notes
          default: ''
        c_min:
          type: number
          maximum: 100.0
          exclusiveMinimum: 0.0
          title: C Min
          description: classification constant c_min (Eq. 6)
          default: 2.0
        c_max:
          type: number
          maximum: 100.0
          exclusiveMinimum: 0.0
          title: C Max
          description: classification constant c_max (Eq. 6)
          default: 2.0
        intervals:
          type: boolean
          title: Intervals
          description: a 90 % interval for every fitted parameter in the report (about twice the fit's
            time)
          default: false
      type: object
      required:
      - fibers
      title: Body_create_fit_fits_post
    Body_create_textile_textiles_post:
      properties:
        curves:
          type: string
          format: binary
          contentMediaType: application/octet-stream
          title: Curves
          description: 'yarn centre curves: BCC (PL, C0, BS), OBJ polylines or the authors'' txt; cm'
        yarn:
          anyOf:
          - type: string
            maxLength: 64
          - type: 'null'
          title: Yarn
          description: yarn id for every curve
        yarns:
          anyOf:
          - type: string
            maxLength: 1000000
          - type: 'null'
          title: Yarns
          description: 'JSON object curve index -> yarn id, e.g. {"0": "preset-silk1"}; overrides yarn
            there'
        scale:
          anyOf:
          - type: number
            maximum: 1000.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Scale
          description: cross-section scale of every yarn
        yarn_radius:
          anyOf:
          - type: number
            maximum: 100.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Yarn Radius
          description: wanted yarn radius in cm (sets each yarn's scale; not with scale)
        spacing:
          type: number
          maximum: 10.0
          exclusiveMinimum: 1.0e-05
          title: Spacing
          description: vertex spacing along the fibers, cm
          default: 0.01
        seed:
          type: integer
          maximum: 9.223372036854776e+18
          minimum: 0.0
          title: Seed
          default: 0
        format:
          type: string
          maxLength: 20
          title: Format
          description: bcc, txt, obj, ply, mitsuba or usd (OpenUSD crate, a prim per yarn)
          default: bcc
        perturb:
          type: boolean
          title: Perturb
          description: the generator's radial perturbation
          default: false
        fiber_radius:
          anyOf:
          - type: number
            maximum: 1.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Fiber Radius
          description: 'fiber radius in cm written by usd (widths) and mitsuba (default: usd each yarn''s
            look''s, mitsuba the first yarn''s)'
      type: object
      required:
      - curves
      title: Body_create_textile_textiles_post
    CheckOut:
      properties:
        ok:
          type: boolean
          title: Ok
        detail:
          type: string
          title: Detail
      type: object
      required:
      - ok
      - detail
      title: CheckOut
    Curve:
      properties:
        x:
          items:
            type: number
          type: array
          title: X
        y:
          items:
            type: number
          type: array
          title: Y
      type: object
      required:
      - x
      - y
      title: Curve
    DraftPreview:
      properties:
        params:
          $ref: '#/components/schemas/YarnParams'
        width:
          type: integer
          maximum: 1024.0
          minimum: 16.0
          title: Width
          description: image width, pixels
          default: 512
        height:
          type: integer
          maximum: 1024.0
          minimum: 16.0
          title: Height
          description: image height, pixels
          default: 256
        spp:
          type: integer
          maximum: 256.0
          minimum: 1.0
          title: Spp
          description: samples per pixel
          default: 32
        length:
          type: number
          maximum: 5.0
          exclusiveMinimum: 0.0
          title: Length
          description: length of yarn shown, cm
          default: 1.0
        seed:
          type: integer
          maximum: 4294967295.0
          minimum: 0.0
          title: Seed
          description: generator and sampler seed
          default: 0
        model:
          type: string
          maxLength: 20
          title: Model
          description: fiber (Chiang et al. 2016) or principled
          default: fiber
        material:
          type: string
          maxLength: 20
          title: Material
          description: cotton, rayon, silk or polyester
          default: cotton
        color:
          anyOf:
          - type: string
            maxLength: 20
          - type: 'null'
          title: Color
          description: 'fiber colour, #rrggbb'
      additionalProperties: false
      type: object
      required:
      - params
      title: DraftPreview
      description: A parameter set and the options of its render (those of ``GET /yarns/{id}/preview.png``).
    ErrorBody:
      properties:
        error:
          $ref: '#/components/schemas/ErrorDetail'
      type: object
      required:
      - error
      title: ErrorBody
    ErrorDetail:
      properties:
        code:
          type: string
          title: Code
        message:
          type: string
          title: Message
        field:
          anyOf:
          - type: string
          - type: 'null'
          title: Field
      type: object
      required:
      - code
      - message
      title: ErrorDetail
    Fibers:
      properties:
        positions:
          items:
            type: integer
          type: array
          title: Positions
          description: x, y, z of every vertex, micrometres
        offsets:
          items:
            type: integer
          type: array
          title: Offsets
          description: first vertex of every curve, then the vertex count
        classes:
          items:
            type: integer
          type: array
          title: Classes
          description: 'per vertex: 0 regular fiber, 1 loop, 2 hair'
        plies:
          items:
            type: integer
          type: array
          title: Plies
          description: 'per curve: the ply it belongs to (0 .. K - 1)'
        shown:
          additionalProperties:
            type: integer
          type: object
          title: Shown
          description: curves shown of each kind, and of the yarn's in the piece
      type: object
      required:
      - positions
      - offsets
      - classes
      - plies
      - shown
      title: Fibers
    Health:
      properties:
        status:
          type: string
          enum:
          - ok
          - degraded
          - down
          title: Status
        database:
          $ref: '#/components/schemas/CheckOut'
        broker:
          $ref: '#/components/schemas/CheckOut'
        worker:
          $ref: '#/components/schemas/CheckOut'
        blobs:
          $ref: '#/components/schemas/CheckOut'
      type: object
      required:
      - status
      - database
      - broker
      - worker
      - blobs
      title: Health
    JobOut:
      properties:
        id:
          type: string
          title: Id
        state:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          title: State
        stage:
          anyOf:
          - type: string
          - type: 'null'
          title: Stage
        progress:
          type: number
          title: Progress
        attempts:
          type: integer
          title: Attempts
        max_attempts:
          type: integer
          title: Max Attempts
        yarn_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Yarn Id
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        options:
          additionalProperties: true
          type: object
          title: Options
        timings:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Timings
        report:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Report
        warnings:
          items:
            type: string
          type: array
          title: Warnings
          description: 'What the fit cannot vouch for, the report''s warnings: a regeneration that does
            not reproduce the scan, a sample spanning under half a ply turn, pieces too short to show
            the loops (docs/fitting.md, "Warnings"). Empty when there are none or no report yet.'
        uploads:
          items:
            $ref: '#/components/schemas/UploadOut'
          type: array
          title: Uploads
        created_at:
          type: string
          format: date-time
          title: Created At
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
        updated_at:
          type: string
          format: date-time
          title: Updated At
      type: object
      required:
      - id
      - state
      - stage
      - progress
      - attempts
      - max_attempts
      - yarn_id
      - reason
      - options
      - timings
      - report
      - uploads
      - created_at
      - started_at
      - finished_at
      - updated_at
      title: JobOut
    JobPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/JobOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
        limit:
          type: integer
          title: Limit
        offset:
          type: integer
          title: Offset
      type: object
      required:
      - items
      - total
      - limit
      - offset
      title: JobPage
    LookOut:
      properties:
        colour:
          type: string
          title: Colour
          description: 'sRGB hex #rrggbb'
        fiber_radius:
          type: number
          title: Fiber Radius
          description: cm
        longitudinal_roughness:
          type: number
          title: Longitudinal Roughness
          description: beta_m of the hair BSDF (Chiang et al. 2016)
        azimuthal_roughness:
          type: number
          title: Azimuthal Roughness
          description: beta_n of the hair BSDF
        scale_tilt:
          type: number
          title: Scale Tilt
          description: cuticle scale angle, degrees
        ior:
          type: number
          title: Ior
          description: index of refraction
        material_class:
          type: string
          title: Material Class
          description: 'cotton, rayon, silk or polyester: from the material, else the name'
      type: object
      required:
      - colour
      - fiber_radius
      - longitudinal_roughness
      - azimuthal_roughness
      - scale_tilt
      - ior
      - material_class
      title: LookOut
      description: 'How the yarn''s fibers look (:func:`core.render.material.look_for`): the yarn''s own
        colour

        and fiber radius where it has them, else its fiber class''s; the rest is the class''s.'
    MaterialCount:
      properties:
        material:
          type: string
          title: Material
          description: the material, in lower case
        yarns:
          type: integer
          title: Yarns
          description: how many yarns of the library are of it
      type: object
      required:
      - material
      - yarns
      title: MaterialCount
    MaterialPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/MaterialCount'
          type: array
          title: Items
      type: object
      required:
      - items
      title: MaterialPage
    Normal:
      properties:
        mean:
          type: number
          title: Mean
        std:
          type: number
          minimum: 0.0
          title: Std
      additionalProperties: false
      type: object
      required:
      - mean
      - std
      title: Normal
      description: A normal distribution ``N(mean, std^2)`` of one flyaway shape quantity.
    PreviewPending:
      properties:
        state:
          type: string
          enum:
          - queued
          - rendering
          title: State
        retry_after:
          type: integer
          title: Retry After
      type: object
      required:
      - state
      - retry_after
      title: PreviewPending
      description: 'The preview is not rendered yet: ask again after ``retry_after`` seconds.'
    RunOut:
      properties:
        start:
          type: integer
          title: Start
          description: first curve of the run
        stop:
          type: integer
          title: Stop
          description: one past its last curve
        yarn_id:
          type: string
          title: Yarn Id
        scale:
          type: number
          title: Scale
        seed:
          type: integer
          title: Seed
        fiber_start:
          anyOf:
          - type: integer
          - type: 'null'
          title: Fiber Start
          description: the run's first fiber in the file, once planned
        fiber_stop:
          anyOf:
          - type: integer
          - type: 'null'
          title: Fiber Stop
          description: one past its last fiber, once planned
      type: object
      required:
      - start
      - stop
      - yarn_id
      - scale
      - seed
      title: RunOut
    RunPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/RunOut'
          type: array
          title: Items
          description: runs of consecutive curves of one yarn, in curve order
        total:
          type: integer
          title: Total
          description: the job's runs
        limit:
          type: integer
          title: Limit
        offset:
          type: integer
          title: Offset
      type: object
      required:
      - items
      - total
      - limit
      - offset
      title: RunPage
    SketchIn:
      properties:
        params:
          $ref: '#/components/schemas/YarnParams'
        length:
          type: number
          maximum: 2.0
          exclusiveMinimum: 0.0
          title: Length
          description: length of the piece, cm
          default: 0.5
        max_vertices:
          type: integer
          maximum: 100000.0
          minimum: 1000.0
          title: Max Vertices
          description: vertex budget
          default: 30000
        seed:
          type: integer
          maximum: 4294967295.0
          minimum: 0.0
          title: Seed
          default: 1
      additionalProperties: false
      type: object
      required:
      - params
      title: SketchIn
    SketchOut:
      properties:
        fibers:
          $ref: '#/components/schemas/Fibers'
        density:
          $ref: '#/components/schemas/Curve'
          description: p(R) of Eq. 1 on R = 0 .. 1 (R / R_ply)
        migration:
          $ref: '#/components/schemas/Curve'
          description: R(theta) / R_i of Eq. 3 over two fiber turns (theta in turns)
      type: object
      required:
      - fibers
      - density
      - migration
      title: SketchOut
    TextileOut:
      properties:
        id:
          type: string
          title: Id
        state:
          type: string
          enum:
          - queued
          - planning
          - running
          - succeeded
          - failed
          - cancelled
          title: State
          description: queued (waiting for a worker to plan it), planning, running, succeeded, failed
            or cancelled
        format:
          type: string
          title: Format
        curves:
          type: integer
          title: Curves
        fibers:
          anyOf:
          - type: integer
          - type: 'null'
          title: Fibers
          description: fiber curves, once planned
        vertices:
          anyOf:
          - type: integer
          - type: 'null'
          title: Vertices
          description: fiber vertices, once planned
        units:
          anyOf:
          - type: integer
          - type: 'null'
          title: Units
          description: work units, once planned
        units_done:
          type: integer
          title: Units Done
        vertices_done:
          type: integer
          title: Vertices Done
        bytes:
          type: integer
          title: Bytes
          description: bytes of the file computed so far (header and finished units)
        total_bytes:
          anyOf:
          - type: integer
          - type: 'null'
          title: Total Bytes
          description: the file's exact size, when known
        progress:
          type: number
          title: Progress
        eta_s:
          anyOf:
          - type: number
          - type: 'null'
          title: Eta S
          description: seconds left, from the rate so far
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        spacing:
          type: number
          title: Spacing
        perturb:
          type: boolean
          title: Perturb
        seed:
          type: integer
          title: Seed
          description: the seed of every curve's yarn (with the curve's own points)
        yarns:
          items:
            $ref: '#/components/schemas/TextileYarnOut'
          type: array
          title: Yarns
          description: the job's yarns in order of first use, each with its runs, curves and fibers counted
        upload:
          type: string
          title: Upload
        created_at:
          type: string
          format: date-time
          title: Created At
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
      type: object
      required:
      - id
      - state
      - format
      - curves
      - fibers
      - vertices
      - units
      - units_done
      - vertices_done
      - bytes
      - total_bytes
      - progress
      - eta_s
      - reason
      - spacing
      - perturb
      - seed
      - yarns
      - upload
      - created_at
      - started_at
      - finished_at
      title: TextileOut
    TextilePage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/TextileOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
        limit:
          type: integer
          title: Limit
        offset:
          type: integer
          title: Offset
      type: object
      required:
      - items
      - total
      - limit
      - offset
      title: TextilePage
    TextileYarnOut:
      properties:
        yarn_id:
          type: string
          title: Yarn Id
        scale:
          type: number
          title: Scale
          description: the yarn's cross-section scale
        runs:
          type: integer
          title: Runs
          description: runs of consecutive curves of this yarn (listed by GET /textiles/{id}/runs)
        curves:
          type: integer
          title: Curves
          description: curves of this yarn
        fibers:
          anyOf:
          - type: integer
          - type: 'null'
          title: Fibers
          description: fibers of this yarn, once planned
      type: object
      required:
      - yarn_id
      - scale
      - runs
      - curves
      - fibers
      title: TextileYarnOut
    UploadOut:
      properties:
        role:
          type: string
          enum:
          - fibers
          - ply_centers
          title: Role
        position:
          type: integer
          title: Position
        name:
          type: string
          title: Name
        size:
          type: integer
          title: Size
        sha256:
          type: string
          title: Sha256
      type: object
      required:
      - role
      - position
      - name
      - size
      - sha256
      title: UploadOut
    YarnCreate:
      properties:
        name:
          type: string
          maxLength: 200
          minLength: 1
          title: Name
        material:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          title: Material
        notes:
          type: string
          maxLength: 10000
          title: Notes
          default: ''
        colour:
          anyOf:
          - type: string
            description: 'sRGB hex #rrggbb'
            examples:
            - '#8a2b2b'
          - type: 'null'
          title: Colour
        fiber_radius:
          anyOf:
          - type: number
            maximum: 0.1
            minimum: 1.0e-05
            description: fiber radius, cm
          - type: 'null'
          title: Fiber Radius
        params:
          $ref: '#/components/schemas/YarnParams'
      additionalProperties: false
      type: object
      required:
      - name
      - params
      title: YarnCreate
    YarnDerive:
      properties:
        name:
          anyOf:
          - type: string
            maxLength: 200
            minLength: 1
          - type: 'null'
          title: Name
        material:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          title: Material
        notes:
          anyOf:
          - type: string
            maxLength: 10000
          - type: 'null'
          title: Notes
        colour:
          anyOf:
          - type: string
            description: 'sRGB hex #rrggbb'
            examples:
            - '#8a2b2b'
          - type: 'null'
          title: Colour
          description: 'sRGB hex #rrggbb (default: the parent''s)'
        fiber_radius:
          anyOf:
          - type: number
            maximum: 0.1
            minimum: 1.0e-05
            description: fiber radius, cm
          - type: 'null'
          title: Fiber Radius
          description: 'fiber radius, cm (default: the parent''s)'
        scale:
          additionalProperties:
            type: number
          type: object
          maxProperties: 64
          title: Scale
          examples:
          - fiber_pitch: 0.1
            hair_density: 3
        set:
          additionalProperties: true
          type: object
          maxProperties: 64
          title: Set
          examples:
          - ellipse_x: 0.02
            ellipse_y: 0.01
      additionalProperties: false
      type: object
      title: YarnDerive
      description: 'An edited copy of a yarn (the paper''s Fig. 17): ``scale`` multiplies fields, ``set``

        replaces them; for a flyaway distribution (``Normal``) a scale multiplies mean and std.

        Material, colour and fiber radius not given are the parent''s.'
    YarnOut:
      properties:
        id:
          type: string
          title: Id
        name:
          type: string
          title: Name
        material:
          anyOf:
          - type: string
          - type: 'null'
          title: Material
        notes:
          type: string
          title: Notes
        colour:
          anyOf:
          - type: string
          - type: 'null'
          title: Colour
          description: 'the yarn''s own fiber colour; null: its class''s (see look)'
        fiber_radius:
          anyOf:
          - type: number
          - type: 'null'
          title: Fiber Radius
          description: 'the yarn''s own fiber radius, cm; null: its class''s'
        look:
          $ref: '#/components/schemas/LookOut'
        source:
          type: string
          enum:
          - preset
          - fit
          - created
          - derived
          title: Source
        owner_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Owner Id
          description: key id of the owner; null for the presets
        parent_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Parent Id
        fit_job_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Fit Job Id
        created_at:
          type: string
          format: date-time
          title: Created At
        params:
          anyOf:
          - $ref: '#/components/schemas/YarnParams'
          - additionalProperties: true
            type: object
          title: Params
          description: the parameter set; as stored, unchecked, when params_error is set
        params_error:
          anyOf:
          - type: string
          - type: 'null'
          title: Params Error
          description: why the stored parameters are outside the bounds of this version (a yarn written
            by an older one); null for a valid set
      type: object
      required:
      - id
      - name
      - material
      - notes
      - colour
      - fiber_radius
      - look
      - source
      - owner_id
      - parent_id
      - fit_job_id
      - created_at
      - params
      title: YarnOut
    YarnPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/YarnOut'
          type: array
          title: Items
        total:
          type: integer
          title: Total
        limit:
          type: integer
          title: Limit
        offset:
          type: integer
          title: Offset
      type: object
      required:
      - items
      - total
      - limit
      - offset
      title: YarnPage
    YarnParams:
      properties:
        plies:
          type: integer
          maximum: 16.0
          minimum: 1.0
          title: Plies
          description: 'K: number of plies per yarn.'
        fibers_per_ply:
          type: integer
          maximum: 5000.0
          minimum: 1.0
          title: Fibers Per Ply
          description: 'm: number of regular fibers per ply.'
        ply_radius:
          type: number
          maximum: 10.0
          exclusiveMinimum: 0.0
          title: Ply Radius
          description: 'R_ply: yarn radius; ply centres sit at R_ply/2 from the yarn axis (Eq. 5).'
        ply_pitch:
          type: number
          maximum: 1000000.0
          minimum: -1000000.0
          title: Ply Pitch
          description: 'alpha_ply: ply twist pitch, length per turn; the sign is the direction (Eq. 4).'
        ellipse_x:
          type: number
          maximum: 10.0
          exclusiveMinimum: 0.0
          title: Ellipse X
          description: 'e_X: ply cross-section semi-axis along the tangent direction (Eq. 4).'
        ellipse_y:
          type: number
          maximum: 10.0
          exclusiveMinimum: 0.0
          title: Ellipse Y
          description: 'e_Y: ply cross-section semi-axis along the radial direction (Eq. 4).'
        density_epsilon:
          type: number
          maximum: 0.5
          minimum: 0.0
          title: Density Epsilon
          description: 'epsilon: floor of the cross-sectional fiber density (Eq. 1).'
        density_beta:
          type: number
          maximum: 100.0
          minimum: 0.0
          title: Density Beta
          description: 'beta: fall-off of the cross-sectional fiber density (Eq. 1).'
        fiber_pitch:
          type: number
          maximum: 1000000.0
          minimum: -1000000.0
          title: Fiber Pitch
          description: 'alpha: fiber twist pitch inside a ply, length per turn, signed (Eq. 2).'
        migration_min:
          type: number
          maximum: 1.0
          minimum: 0.0
          title: Migration Min
          description: 'R_min: smallest relative fiber radius under migration (Eq. 3).'
        migration_max:
          type: number
          maximum: 1.0
          exclusiveMinimum: 0.0
          title: Migration Max
          description: 'R_max: largest relative fiber radius under migration (Eq. 3).'
        migration_frequency:
          type: number
          maximum: 1000.0
          minimum: 0.0
          title: Migration Frequency
          description: 's: migration cycles per fiber turn (Eq. 3).'
        loop_density:
          type: number
          maximum: 10000.0
          minimum: 0.0
          title: Loop Density
          description: 'rho_loop: loop flyaways per unit length per ply (Sec. 4.3).'
        hair_density:
          type: number
          maximum: 10000.0
          minimum: 0.0
          title: Hair Density
          description: 'rho_hair: hair flyaways per unit length per ply (Sec. 4.3).'
        loop_max_radius:
          $ref: '#/components/schemas/Normal'
          description: 'R_loop_max: peak radius of a loop flyaway.'
        hair_min_radius:
          $ref: '#/components/schemas/Normal'
          description: 'R_hair_min: radius where a hair leaves (Eq. 11).'
        hair_span_radius:
          $ref: '#/components/schemas/Normal'
          description: 'R_hair_span: radial extent of a hair (Eq. 11).'
        hair_span_z:
          $ref: '#/components/schemas/Normal'
          description: 'z_hair_span: axial extent of a hair (Eq. 11).'
        hair_span_theta:
          $ref: '#/components/schemas/Normal'
          description: 'theta_hair_span: angular extent of a hair, radians (Eq. 11).'
      additionalProperties: false
      type: object
      required:
      - plies
      - fibers_per_ply
      - ply_radius
      - ply_pitch
      - ellipse_x
      - ellipse_y
      - density_epsilon
      - density_beta
      - fiber_pitch
      - migration_min
      - migration_max
      - migration_frequency
      - loop_density
      - hair_density
      - loop_max_radius
      - hair_min_radius
      - hair_span_radius
      - hair_span_z
      - hair_span_theta
      title: YarnParams
      description: 'Every parameter of the procedural yarn model (Table 1).


        Each field''s description carries the paper''s symbol and equation.'
    YarnUpdate:
      properties:
        name:
          anyOf:
          - type: string
          - type: 'null'
          title: Name
          description: 1 to 200 characters
        notes:
          anyOf:
          - type: string
          - type: 'null'
          title: Notes
          description: at most 10,000 characters
      additionalProperties: false
      type: object
      title: YarnUpdate
      description: A yarn's new name and/or notes; its parameters never change (derive a yarn for that).
